# Tests of firmware/.
