"""Reading the behavioral navigation dataset and preparing instructions."""

from app.data.dataset import DatasetError, Example, load_split, parse_answer

__all__ = ["DatasetError", "Example", "load_split", "parse_answer"]
