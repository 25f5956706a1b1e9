"""Word senses: keeping the knowledge of an object type from another sense of its word.

ConceptNet mixes senses: /c/en/apple is the fruit and the company, /c/en/watch the clock and the
verb ("keep watch"), /c/en/safe the strongbox and the adjective ("a safe place"), /c/en/remote
the controller and "far away". The paper filtered its graph by hand; these rules are that filter,
kept as data. An edge at an object entity is rejected when

- ConceptNet tags that end with a part of speech other than a noun (aloof's ``/c/en/safe/a``);
- the entity is a verb or an adjective too, and the edge puts it in a slot only that sense fills
  (the tail of UsedFor for a verb: "television UsedFor watch"; the tail of HasProperty for an
  adjective: "home HasProperty safe");
- the other end names the other sense (apple -> computer brand, watch -> shift, bat -> mammal).

Rejected edges are kept in keqa.kg_rejected_edges with the reason.
"""

from __future__ import annotations

import re

# Entities that are also a verb / an adjective, as an object type's word.
VERB_TOO = {"watch", "box", "pan", "tap", "sink", "bowl", "mirror", "switch", "shower", "fork",
            "spoon", "mug", "bottle", "counter", "iron"}
ADJECTIVE_TOO = {"safe", "remote", "blind", "counter"}

VERB_SLOTS = {
    ("tail", "UsedFor"), ("tail", "CapableOf"), ("tail", "HasSubevent"), ("tail", "HasFirstSubevent"),
    ("tail", "HasLastSubevent"), ("tail", "HasPrerequisite"), ("tail", "MotivatedByGoal"),
    ("tail", "Causes"), ("tail", "CausesDesire"), ("tail", "Desires"), ("head", "HasSubevent"),
    ("head", "HasFirstSubevent"), ("head", "HasLastSubevent"), ("head", "HasPrerequisite"),
    ("head", "MotivatedByGoal"), ("head", "Causes"), ("head", "MannerOf"), ("tail", "MannerOf"),
    ("head", "Entails"), ("tail", "Entails"),
}
ADJECTIVE_SLOTS = {
    ("tail", "HasProperty"), ("tail", "NotHasProperty"), ("tail", "Desires"), ("tail", "CausesDesire"),
    ("head", "Antonym"), ("tail", "Antonym"), ("head", "SimilarTo"), ("tail", "SimilarTo"),
}

# The other end of an edge that shows the other sense (regular expressions on the URI's term).
OTHER_SENSE = {
    "apple": r"comput|^mac(intosh)?$|iphone|ipod|ipad|company|corporation|brand|^windows$|microsoft|"
             r"steve_jobs|software|technology|ethnic_slur|pejorative|^slang$|^baseball$|big_apple|new_york",
    "watch": r"^(shift|guard|sentry|lookout|vigil|period_of_time|watchfulness|see|look|observe|view|check|"
             r"witness|attention|catch|take_in|nautical|film|movie|tv|television|scenery|sport|bird|eye|"
             r"judge|rolodex|one_way_to_learn|go_to_film|keep_watch|keep_an_eye_on)$|^see_|show|program",
    "safe": r"danger|unsafe|harm|^comfortable$|^secure$|protected|^fear$|^drop$|poison|condom|^baseball$|"
            r"^slang$|^uk$|^home$|^person$|dishwasher_safe|old_bicycle|safety_pin|it_important_to|"
            r"harbour|safe_place|^sound$|^good$",
    "remote": r"^far|distant|isolat|seclud|outlying|remote_(area|location|place)|unlikely|^slight$|faint",
    "pot": r"cannabis|marijuana|marijauna|^belly$|pot_belly|^stake$|^kitty$|^batch$|^toilet$|jackpot|"
           r"^grass$|^weed$|drug|^pool$|^name$|cloud_m",
    "pan": r"planet|mammal_genus|goat_god|^god$|peter_pan|^japan$|^movie$|disparage|^travel$|^tilt$|"
           r"sluice|^wash$|^potato$",
    "box": r"^blow$|shrub|^tree$|^sport$|boxing|punch|^hit$|^seat$|^area$|^coach$|balcony|ball_field|"
           r"ballpark|theater|^computer$|^noun$",
    "tap": r"^touch$|dance|knock|^rap$|^hit$|^tip$|^pink$|exploit|solicit|telephone|attention|signal|"
           r"movement|^plate$|^plug$|^ohio$|^cut$|^draw$|^sound$|^walk$|^supply$|constructed_route|conduit",
    "ball": r"^dance$|^party$|celebration|^event$|software|video_game|^pitch$|^structure$|agglomeration|"
            r"ballroom|testicle|teste",
    "bat": r"animal|mammal|rodent|^fly$|wing|cave|belfry|attic|mosquito|upside_down|forest|meadow|^tree$|"
           r"^zoo$|^bird$|^turn$|carlsbad|^bridge$|^park$|^kip$|^cream$|adipose|^tab$",
    "ottoman": r"dynasty|empire|turk",
    "tissue": r"bod(y|ies)|^cell$|^organ$|^skin$|muscle|living_thing|group_of_cells|organism|meristem|"
              r"adiposity|epithel|epiderm|isthmus|non_fluidlike|tissuemembrane|^alive$|"
              r"(amitotic|animal|bone|bowel|brain|endocrine_gland|fungus|intestinal|kidney|liver|lung|"
              r"mitotic|pancreatic|photophore|plant|small_intestine|spleen|stomach|testicle)_tissue",
    "stool": r"dung|shit|fec|^toilet$|entice|^make$|tiller|stump",
    "sink": r"descend|slump|^bury$|^dip$|sinkhole|natural_process|cesspool|posture|^move$|^source$|^sink$",
    "counter": r"calculator|register|^person$|^count|counterpunch|rejoinder|antagonistic|anticipate|"
               r"^answer$|leather|^boot$|^shoe$|game_equipment|disintegration|visitor",
    "switch": r"birch|^cane$|rattan|ferule|hairpiece|punishment|railroad|basketball_play|^trade$|^flag$|"
              r"^change$|^shift$|^leap$|^break$|^back$|^cut$|^regular$|switcheroo|scissors|fickle",
    "plate": r"anode|crust|cut_of_beef|entree|illustration|shield|smoothness|structural_member|false_teeth|"
             r"dental|home_plate|^tube$|^coat$|^sheet$",
    "bowl": r"^ball$|^game$|^sport$|^pipe$|crater|stadium|^roll$|hurl|^play$|^wheel$|lawn_bowling|cut_hair|"
            r"athletic_event|musical_event",
    "mug": r"hold_up|mugging|^rob|^face$",
    "table": r"array|^chart$|mesa|plateau|postpone|defer|shelve|^information$|^data$|statistic",
    "bed": r"river|seabed|stratum|^layer$|^bottom$|^plot$|flower_?bed|^garden$",
    "chair": r"chairman|chairperson|president|professorship|^head$|electric_chair|^lead$|moderate|preside",
    "key": r"music|tonality|island|^cay$|signature|^scale$|^pitch$|^answer$|solution|legend|crucial|"
           r"important|central",
    "card": r"^game$|poker|playing|joker|character|^wit$|comedian|^wag$|bill_of_fare|^menu$",
    "cup": r"trophy|prize|world_cup|^bra$",
    "fork": r"road|branch|furcation|^split$|divide|river",
    "mirror": r"reflect|mimic|^copy$|imitat|echo",
    "bread": r"money|^cash$|dough|livelihood|lolly|boodle",
    "lettuce": r"money|^cash$|lolly|boodle",
    "potato": r"couch_potato",
    "candle": r"candela|candlepower|luminous|^unit$",
    "drawer": r"draftsman|artist|cartoonist|illustrator|^person$|underwear|knickers|bloomers|panties",
    "dresser": r"^person$|costumier|dressmaker",
    "cabinet": r"government|minister|council|advis|president|shadow_cabinet|politic",
    "blind": r"sightless|unsighted|blind_person|blindness|^eye$|^see$|vision|pretext|subterfuge|deception|"
             r"hunting|^hide$",
    "window": r"^computer$|software|^gui$|interface|^windows$|microsoft|opportunity|^period$|time_window",
    "kettle": r"kettledrum|timpani|^drum$|kettle_of_fish|hawk",
    "plunger": r"diver|gambler|speculator|piston",
    "spoon": r"golf|spoonful|^neck$|cuddle|smooch|^kiss$",
    "pencil": r"pencil_of|^rays?$|beam",
    "boot": r"^kick|booting|reboot|^computer$|trunk|boot_camp|dismiss|^fire$|^sack$|starting",
    "cd": r"certificate_of_deposit|^deposit$|cadmium|civil_defense|^400$|^bank$",
    "burner": r"cd_burner|dvd_burner|^computer$|^phone$|burner_phone|incinerator|^person$|arsonist",
    "soap": r"soap_opera|serial|drama|bribe|money|flattery|soft_soap",
    "racket": r"noise|^din$|clamou?r|clangou?r|uproar|fraud|scheme|swindle|hustle|crime|illegal|extortion|"
              r"racketeer|ballyhoo",
    "shower": r"^party$|bridal|baby_shower|^rain$|precipitation|meteor|celebration|lavish|deluge|"
              r"exhibitionist|^shoot$",
    "glass": r"container|vessel|drinking|glassful|tumbler|goblet|^beer$|^wine$|^cup$|spectacles|glasses|"
             r"lens|telescope|meth",
    "bear": r"animal|mammal|carnivore|predator|^zoo$|forest|^wood|^cave$|hibernat|honey|salmon|^fish|^hunt|"
            r"^kill|maul|^wild|claw|^fur$|^paw|polar|grizzly|brown_bear|black_bear|market|stock|investor|"
            r"^carry$|endure|tolerate|^stand$|birth|^yield$|bear_fruit",
    "pen": r"enclosure|^pig|^sty$|playpen|corral|penitentiary|prison|swan",
    "book": r"^reserve|reservation|^engage$|^arrest",
}
_OTHER_SENSE = {f"/c/en/{w}": re.compile(p) for w, p in OTHER_SENSE.items()}

# Head-noun fallbacks of the alias table that name what the object holds or belongs to, not what
# it is a kind of: a salt shaker is no kind of salt, a teddy bear no kind of bear. They are not
# linked, so "an object that is a type of mineral" does not find the salt shaker.
NOT_A_KIND_OF = {("SaltShaker", "salt"), ("PepperShaker", "pepper"), ("TissueBox", "tissue"),
                 ("SoapBottle", "soap"), ("KeyChain", "key"), ("StoveBurner", "stove"),
                 ("ShowerHead", "shower"), ("TeddyBear", "bear")}


def _term(uri: str) -> str:
    return uri[len("/c/en/"):]


def wrong_sense(head: str, relation: str, tail: str, object_entities: set[str],
                head_sense: str | None = None, tail_sense: str | None = None) -> str | None:
    """Why the edge uses an object entity in another sense, or None if it does not."""
    rel = relation.removeprefix("/r/")
    for position, me, other, sense in (("head", head, tail, head_sense), ("tail", tail, head, tail_sense)):
        if me not in object_entities:
            continue
        word = _term(me)
        if sense and sense != "n":
            return f"{me} as part of speech '{sense}', not the object"
        if word in VERB_TOO and (position, rel) in VERB_SLOTS:
            return f"{me} as a verb ({position} of {rel})"
        if word in ADJECTIVE_TOO and (position, rel) in ADJECTIVE_SLOTS:
            return f"{me} as an adjective ({position} of {rel})"
        pattern = _OTHER_SENSE.get(me)
        if pattern and pattern.search(_term(other)):
            return f"{me} in another sense ({_term(other)})"
    return None
