"""The paper's parameter studies: cases, parallel runs, a result cache, tables and plots."""
