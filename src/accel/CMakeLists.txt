# SPDX-License-Identifier: MIT
tritrace_library(tritrace_accel SOURCES placeholder_accel.cpp DEPS tritrace_geometry)
