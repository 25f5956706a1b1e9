"""Rooms from the real AI2-THOR data and their ground-truth scene graphs."""
