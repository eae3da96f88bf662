"""mobman.ident: recursive least squares and the identifiers of the Twil's K's and the WAM's payload."""
