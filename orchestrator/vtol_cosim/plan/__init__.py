"""From a read system to what the loop needs: model descriptions, units, checks, the plan."""
