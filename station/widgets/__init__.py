"""Widgets of the operator station, one per module; each shows one immutable view from station.model."""
