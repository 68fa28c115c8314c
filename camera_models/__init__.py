"""Lenscope camera_models."""
