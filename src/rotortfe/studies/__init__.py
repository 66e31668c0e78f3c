"""Studies the notebooks call: plain data (dicts, arrays, dataclasses), no drawing."""
