"""Locomotion-PC controllers. Holds the joint-space impedance ("freeze") controller."""
