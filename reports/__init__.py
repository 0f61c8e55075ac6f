"""Comparison reports: a data model of a case across codes (`comparison`), its figures
(`figures`), and its renderings as one self-contained HTML file, JSON, CSV and JUnit XML
(`render`)."""
