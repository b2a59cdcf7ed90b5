"""Write a copy of scenario SRC whose phases are one Import of PACKING (material "glass") to OUT.

Usage: python3 benches/import_scenario.py SRC PACKING OUT
"""
import os
import re
import sys

src, packing, out = sys.argv[1:]
s = open(src).read()
s = re.sub(r'phases: \[.*?\n    \],', f'phases: [Import(file: "{os.path.abspath(packing)}", material: "glass")],', s, flags=re.S)
open(out, "w").write(s)
