"""The course's exercises (notebooks 01-03 and 07): each check runs a student's function on fixed inputs and
says what is wrong (``exercises``, with the fixtures and comparisons of ``exercise_tools``); the
reference solutions (``solutions``).

May import: every part (the course teaches them all: notebook 07's checks read experiment 4's committed
runs with ``igx_lite.experiments``); no other part imports the course.
"""
