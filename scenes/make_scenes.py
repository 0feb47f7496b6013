"""Write the generated benchmark meshes into scenes/generated/ (see lightcuts_scenes)."""
import sys

from lightcuts_scenes import main

sys.exit(main())
