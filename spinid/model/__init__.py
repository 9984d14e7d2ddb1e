"""The paper's model, every equation written once: airframe, allocation, rotations, dynamics."""
