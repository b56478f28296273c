# colcon defaults for a workspace that holds this repository under src/.
# colcon stops crawling at a package, so it never looks into msg_defs/ (skirt_msgs)
# under the root package (skirt_ros). Link this file into the workspace root,
#   cd ~/skirt_ws && ln -s src/skirt_ros/colcon_defaults.yaml .
# and a plain `colcon build` (test, list, ...) finds both packages. colcon reads
# ./colcon_defaults.yaml of the directory it runs in (colcon-defaults 0.2.9, as pinned in
# requirements.txt, does; an older one needs --base-paths . src/skirt_ros/msg_defs).
build:
  base-paths: [., src/*/msg_defs]
test:
  base-paths: [., src/*/msg_defs]
list:
  base-paths: [., src/*/msg_defs]
info:
  base-paths: [., src/*/msg_defs]
graph:
  base-paths: [., src/*/msg_defs]
