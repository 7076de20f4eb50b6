"""Contact-aware control QP, online contact-stiffness estimation and contact force measurement; controller and estimator nodes."""
