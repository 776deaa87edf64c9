"""The paper's studies: Table I, Fig. 3, tracking, the look-ahead and certificate studies."""
