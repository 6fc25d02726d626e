# Tests of net/.
