"""The navplan HTTP service: FastAPI app, map catalog, inference and metrics."""
