"""Run-time side of roughgen: the C loop (``runtime/c``) and the Python loader. Never imports CasADi."""
