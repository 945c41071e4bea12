"""The plants an episode runs on: the paper's noisy model (batched) and the PyBullet world built
from a scenario."""
