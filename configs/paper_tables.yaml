# The paper's reported numbers (Tables 1 and 2), read from the OCR text with its misreadings
# corrected (e.g. the VI memory "354GB" is 41^6 x 8 B = 35.4 GB). Used by `vmcdp compare`; never by the solvers.
# Memory units are binary (1 KB = 1024 B), as Table 2 implies (234.375 KB = 10,000 x 24 B / 1024).
table1:
  title: "Table 1, Example 1: UAV angular-rate tracking (paper: 3.7 GHz CPU, 64 GB RAM; T = 0.1 s; 200 steps)"
  methods:
    vi: {search_space: "41^6 state-action nodes", cpu_time_per_step: 23.8, memory: "35.4 GiB", performance_index: 2.516}
    id-vi: {search_space: "41^3 state nodes", cpu_time_per_step: 0.409, memory: "3.15 MiB", performance_index: 2.447}
    id-vmc-vi: {search_space: "41 PCP nodes", cpu_time_per_step: 0.000625, memory: "1.96 KiB", performance_index: 2.631}
  text_ratios:   # as stated in the paper's text: ID-VMC-VI is ... times faster / uses ... times less memory
    time: {id-vi: 654, vi: 38080}
    memory: {id-vi: 1607}
  footnotes:
    - "The OCR text reads the VI memory as \"354GB\"; 41^6 nodes x 8 B = 35.4 GB, which is used here."
table2:
  title: "Table 2, Example 2: skid-steer vehicle, minimum time (paper: 2.6 GHz CPU, 16 GB RAM; T = 0.1 s)"
  methods:
    id-vi: {search_space: "100 x 100 state nodes", cpu_time_per_step: 5.652, memory: "234.375 KiB", performance_index: 7.8}
    id-vmc-vi: {search_space: "100 PCP nodes", cpu_time_per_step: 0.029, memory: "2.344 KiB", performance_index: 7.8}
  text_ratios:
    time: {id-vi: 194}
    memory: {id-vi: 100}
  footnotes: []
