"""The paper's case studies: Lorenz synchronization (Section 5.2) and the pendulum hybrid observer (Section 5.1)."""
