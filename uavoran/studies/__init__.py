"""The research harness around the learner: the paper's experiments, the transfer study and its
survival statistics, the runners that spread trainings over processes or a Ray cluster, and
the shipped from-scratch reference."""
