"""Procedural navigation courses: a seeded route of waypoints with obstacles placed on its legs
by kind and difficulty, every course checked solvable on the ground-truth occupancy.

    husky-sim course --seed 3 --difficulty medium --out runs/course-3   # husky_sim.cli.course
    course: {seed: 3, difficulty: medium, waypoints: 6}      # a scenario's section
    run_sweep(..., variant="husky_sim.courses:course_variant")  # one course per seed

Files: config (the section, the difficulty levels), route (start and waypoints), features (one
builder per obstacle kind), layout (fitting features and clutter), generator (attempts and the
solvability check), writer and figure (the course's files), scenario (scenarios and sweeps).
"""

from husky_sim.courses.config import DIFFICULTIES, FEATURE_KINDS, CourseConfig
from husky_sim.courses.features import Feature
from husky_sim.courses.generator import Course, Leg, generate_course
from husky_sim.courses.scenario import course_variant, with_course

__all__ = [
    "DIFFICULTIES",
    "FEATURE_KINDS",
    "Course",
    "CourseConfig",
    "Feature",
    "Leg",
    "course_variant",
    "generate_course",
    "with_course",
]
