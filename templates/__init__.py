"""LIGGGHTS deck templates (Jinja2), installed as the package ``dem.templates``."""
