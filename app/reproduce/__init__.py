"""`tpfc reproduce`: every published result is a named experiment whose data make its page."""
