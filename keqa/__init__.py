"""keqa: knowledge-based embodied question answering that lives in PostgreSQL."""

__version__ = "0.1.0"
