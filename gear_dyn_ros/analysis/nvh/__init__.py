"""NVH analysis of a run: order tracking, time-synchronous averages, condition indicators,
Campbell diagrams and the NVH part of ``analyze``.
"""
