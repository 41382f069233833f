"""Making policies: a teacher's training run and its checkpoint selection, a student's distillation and
export, the actuator net's data and fit, the demo."""
