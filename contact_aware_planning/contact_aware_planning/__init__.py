"""Elastic-band model, null-space goal optimisation and contact-aware BiTRRT behind a PlanReach action."""
