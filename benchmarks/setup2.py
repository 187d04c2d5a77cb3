"""Every static algorithm on Setup2 arm-sounds (issue 7): `make bench-setup2`.

Same options as benchmarks/compare.py (--episodes, --seeds, --jobs ...).
"""

from compare import main

if __name__ == "__main__":
    main("arm-sounds", "random,sagg-riac,sgim-acts,im-pb,sgim-pb", "setup2", "benchmarks/setup2.py",
         complex_tasks=("blue_sound", "green_sound", "tune"))
