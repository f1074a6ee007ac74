"""One scenario per figure and table of the study (`gearfmu reproduce`)."""
