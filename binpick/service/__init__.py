"""The pick service: a warm picker over HTTP for a robot cell, with a live web view
(`python -m binpick serve`; binpick/service/app.py)."""
