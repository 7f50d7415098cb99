"""The fetch mission: a spoken or typed command to a delivered object.

LISTEN -> SEARCH -> PLAN_GRASP -> PRE_GRASP -> GRASP -> VERIFY_GRASP -> RETURN
-> DELIVER -> DONE, as a pure transition function with the effects
(navigation, manipulation, speech) outside it, a parser from words to a
validated command, and a journal that survives a crash.
"""
