# Tests of hal/.
