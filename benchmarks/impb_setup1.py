"""IM-PB against SAGG-RIAC and Random on Setup1 (issue 3): `make bench-impb`.

Same options as benchmarks/compare.py (--episodes, --seeds, --jobs ...).
"""

from compare import main

if __name__ == "__main__":
    main("arm-pen-joysticks", "random,sagg-riac,im-pb", "impb_setup1", "benchmarks/impb_setup1.py",
         complex_tasks=("drawing", "character"))
