"""The paper's experiments (Figs. 9-12, Table 4) as resumable sweeps."""
