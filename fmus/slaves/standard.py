"""The FMI standard this copy of the slave layer serves: "2.0" in the source tree and in an FMI 2.0
FMU. An FMI 3.0 FMU's bundle carries this file with "3.0" instead (written by fmus/build.py), so
the same slave and model code is bundled into both, under different package names."""

FMI_VERSION = "2.0"
