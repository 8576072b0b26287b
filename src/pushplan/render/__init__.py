"""Seeing plans: rendered frames and video (`render`), and the paper's figures (`plots`)."""
