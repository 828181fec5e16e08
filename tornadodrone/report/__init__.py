"""Turn run folders (eval, baseline, train, fly) into the paper's tables and figures."""
