"""Planar pushing: a footprint on a table, the quasi-static model, planning and executing where nothing lifts."""
