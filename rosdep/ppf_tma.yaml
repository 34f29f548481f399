# rosdep keys that ppf_tma's package.xml uses and rosdistro's rosdep/*.yaml did not define
# (checked against ros/rosdistro 8468e88, 2026-08-22). Names follow rosdistro's conventions:
# python3-<Debian package> for a package Debian and Ubuntu ship, python3-<name>-pip for a
# pip-only one. The one list of ppf_tma's dependencies is ppf_tma/dependencies.py.
#
# Use:  echo "yaml file://$PWD/rosdep/ppf_tma.yaml" | \
#         sudo tee /etc/ros/rosdep/sources.list.d/50-ppf-tma.list && rosdep update
python3-dask:
  debian: [python3-dask]
  ubuntu: [python3-dask]
python3-distributed:
  debian: [python3-distributed]
  ubuntu: [python3-distributed]
python3-lz4:
  debian: [python3-lz4]
  ubuntu: [python3-lz4]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
