"""Reports: tables, JSON, figures."""
