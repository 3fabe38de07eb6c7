"""Running the notebooks: ``stages`` (the stages in order and their quick sizes), ``params`` (the rule
of every notebook parameter), ``rules`` (the rules' vocabulary and their one-line error), ``pipeline``
(profiles, checks, the order of a run), ``execute`` (one stage under papermill: kernel, signals, failure
records), ``provenance`` (the commit and CPU every executed notebook records), ``sweeps`` (resumable
sweeps on Dask), ``findings`` (rerun a notebook's findings cell on its saved tables), ``reshape``
(committed tables renamed to the one comparison schema after their run, on the record) and ``readme``
(the README's findings and results sections, assembled)."""
