# Examples for users: nothing to build. subscribe_heading.py needs the generated Python types
# (build/lcmtypes/python) and LCM's Python binding (pip install lcm); test/tools runs it when
# that binding is importable.
