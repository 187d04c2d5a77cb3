"""SGIM-PB against SGIM-ACTS, IM-PB, SAGG-RIAC and Random on Setup1 (issue 4): `make bench-sgimpb`.

Same options as benchmarks/compare.py (--episodes, --seeds, --jobs ...).
"""

from compare import main

if __name__ == "__main__":
    main("arm-pen-joysticks", "random,sagg-riac,sgim-acts,im-pb,sgim-pb", "sgimpb_setup1", "benchmarks/sgimpb_setup1.py",
         complex_tasks=("drawing", "character"))
