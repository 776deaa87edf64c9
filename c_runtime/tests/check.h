/* The C tests' one assertion: on failure, the file, line and condition on stderr, exit code 1. */
#ifndef QN_TESTS_CHECK_H
#define QN_TESTS_CHECK_H

#include <stdio.h>
#include <stdlib.h>

#define CHECK(cond)                                                                   \
    do {                                                                              \
        if (!(cond)) {                                                                \
            fprintf(stderr, "FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);           \
            exit(1);                                                                  \
        }                                                                             \
    } while (0)

#endif /* QN_TESTS_CHECK_H */
