"""The registry of diagnostic codes: one stable code per kind of problem.

E01xx syntax, E02xx names, E03xx types and values, E04xx geometry and motion,
E05xx realizability and limits, E06xx command-line inputs (overrides, files).
Stages pass these constants to `Diagnostics.error` so tests and editors can rely on them.
"""

# Syntax
SYNTAX = "E0101"              # unexpected token / character
UNEXPECTED_EOF = "E0102"      # input ended early
BAD_NUMBER = "E0103"          # malformed numeric literal
BAD_STRING = "E0104"          # unterminated or malformed string

# Names
UNKNOWN_NAME = "E0201"        # reference to an undeclared name
DUPLICATE_NAME = "E0202"      # a name declared twice in one scope
WRONG_KIND = "E0203"          # a name of the wrong kind (a region where a place is needed, ...)
ROBOT_COUNT = "E0204"         # not exactly one robot block
MISSING_MEMBER = "E0205"      # a required member is missing (start, body, roadmap, ...)
BAD_INDEX = "E0206"           # agent index out of range, or an index on a lone agent
UNKNOWN_FIELD = "E0207"       # `.x` that names no field

# Types and values
TYPE_MISMATCH = "E0301"       # operand or assignment of the wrong type
NOT_BOOLEAN = "E0302"         # goal/require/assume/pre body must be boolean
BAD_RANGE = "E0303"           # empty range LO..HI or init outside the range
NOT_CONSTANT = "E0304"        # a number required, something else given
BAD_OVERRIDE = "E0305"        # -D NAME=VALUE problems
DIVISION = "E0306"            # division by zero or by a non-constant
ROBOT_STATE_IN_ASSUME = "E0307"  # `assume always` mentions robot state
OUTLINE_ERROR = "E0308"       # bad outline reference or ?x use
BAD_ASSIGN = "E0309"          # assignment to something that is not a variable
BAD_ARGUMENT = "E0310"        # wrong number/kind of arguments

# Geometry and motion
BAD_RECT = "E0401"            # inverted or empty rectangle
OUT_OF_BOUNDS = "E0402"       # a place, region or cell outside the bounds
BAD_CELLS = "E0403"           # cells must be positive integers
NOT_ON_GRID = "E0404"         # grid roadmap: a named place not on a cell centre
IN_COLLISION = "E0405"        # a place or a link in collision
URDF_ERROR = "E0406"          # missing/malformed URDF, unknown links
ROADMAP_ERROR = "E0407"       # a roadmap that cannot be built as asked

# Realizability and limits
UNREALIZABLE = "E0501"
LIMIT = "E0502"
UNSUPPORTED = "E0503"          # a construct the game lowering does not support yet

INTERNAL = "E0700"
