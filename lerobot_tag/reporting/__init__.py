"""What every results page shares: statistics at the right unit, the verdict rule of the primary claims,
the page's p-value family, provenance, figures, and the page as a list of sections.

- :mod:`.stats`: Wilson intervals, the exact sign test, the hierarchical bootstrap over training seeds,
  Holm and Benjamini-Hochberg;
- :mod:`.verdict`: the primary claims of a config and the rule that gives each its verdict;
- :mod:`.pvalues`: the exploratory p-values of a page and their q-values;
- :mod:`.page`: a page as a list of :class:`~.page.Section` objects with one contract;
- :mod:`.provenance`, :mod:`.figures`, :mod:`.layout`: what a cell records, plots, the results layout's names.

The experiment and the attention tool both build on it; it imports neither.
"""
