"""The course's exercises (notebooks 01-03): each check runs a student's function on fixed inputs and
says what is wrong (``exercises``, with the fixtures and comparisons of ``exercise_tools``); the
reference solutions (``solutions``).

May import: the method and itself.
"""
