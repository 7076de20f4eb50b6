#!/usr/bin/env bash
# Rewrite requirements-lock.txt from the current .venv (only distributions pip installed).
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/python - <<'PY'
import importlib.metadata as md
rows = sorted({f"{d.metadata['Name']}=={d.version}" for d in md.distributions()
               if (d.read_text('INSTALLER') or '').strip() == 'pip' and not d.read_text('direct_url.json')},
              key=str.lower)
open('requirements-lock.txt', 'w').write(
    "# Full pin set (pip constraints) of the environment that requirements.txt resolves to.\n"
    "# Regenerate with scripts/lock.sh after changing requirements.txt.\n" + "\n".join(rows) + "\n")
print(len(rows), "pins")
PY
