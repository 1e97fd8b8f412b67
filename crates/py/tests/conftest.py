import os
import sys

# The tests import the installed wheel (scripts/setup-python builds and installs it).
sys.dont_write_bytecode = True
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
