"""The simulated scene: Newton model, solver, thread models, and what runs inside a step."""
