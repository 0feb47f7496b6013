"""Write the generated benchmark meshes into scenes/generated/ (see lightcuts_mi/scenegen.py)."""
import sys

from lightcuts_mi.scenegen import main

sys.exit(main())
