"""The paper's case studies reproduced: tables, analysis reports."""
