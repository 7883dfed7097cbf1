"""Populations of shoulder CORs: the population CSV and the ANSUR II population model."""

from exodesign.population.ansur import (
    ANSUR_SOURCE,
    AnsurShoulderModel,
    AnsurTable,
    ansur_population,
    ansur_table,
)
from exodesign.population.csvfile import (
    population_csv_text,
    read_population_csv,
    write_population_csv,
)
from exodesign.population.model import Population, SubjectTable, relative_weights

__all__ = [
    "ANSUR_SOURCE",
    "AnsurShoulderModel",
    "AnsurTable",
    "Population",
    "SubjectTable",
    "ansur_population",
    "ansur_table",
    "population_csv_text",
    "read_population_csv",
    "relative_weights",
    "write_population_csv",
]
