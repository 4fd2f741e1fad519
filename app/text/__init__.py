"""Instruction preprocessing, vocabularies and word embeddings."""
