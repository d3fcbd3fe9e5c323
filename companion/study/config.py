"""The comparative study's configuration: the potential field's and every other planner's."""

from __future__ import annotations

from pydantic import Field

from companion.core.descent import PlannerConfig
from companion.core.section import Section


class FloydConfig(Section):
    """Floyd-Warshall's size guard: its time grows as cells^3 and its memory as cells^2."""

    max_cells: int = Field(
        2048, gt=0, description="largest grid (width x height) it accepts [cells]; ~3 s at 2048"
    )


class GeneticConfig(Section):
    """The genetic algorithm over waypoint paths; seeded, so a run repeats exactly."""

    seed: int = Field(0, ge=0, description="random seed [-]")
    population: int = Field(40, ge=4, description="individuals per generation [-]")
    generations: int = Field(100, ge=1, description="generations evolved [-]")
    waypoints: int = Field(6, ge=1, description="largest number of waypoints of a path [-]")
    crossover_rate: float = Field(
        0.8, ge=0, le=1, description="probability two parents exchange tails [-]"
    )
    mutation_rate: float = Field(
        0.3, ge=0, le=1, description="probability of each mutation of a child [-]"
    )
    collision_penalty: float = Field(
        1000.0, gt=0, description="fitness cost of one blocked cell on a path [cells]"
    )
    tournament: int = Field(3, ge=2, description="individuals drawn per selection [-]")
    elite: int = Field(2, ge=0, description="best individuals copied unchanged [-]")


class StudyConfig(PlannerConfig):
    """Everything ``companion plan`` and ``companion bench`` need, one section per planner."""

    floyd: FloydConfig = FloydConfig()
    ga: GeneticConfig = GeneticConfig()
