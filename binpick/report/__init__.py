"""Tables, figures, the dataset preview and the regression guard."""
